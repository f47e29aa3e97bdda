"""``anima view``: interactive 3D in the browser (viser). Frames are computed up front by the producers in
:mod:`anima.view.sources`, then :class:`anima.view.viewer.Viewer` streams them to the page."""
