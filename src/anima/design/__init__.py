"""Transform2Act (thesis ch. 3): one policy that designs a body (skeleton, then attributes) and controls it.

Modules, each readable on its own:

- ``graph``: :class:`~anima.design.graph.Design` (a tree of joints with bounded attributes), the skeleton
  and attribute edits, random designs, JSON save/load;
- ``build``: designs to MuJoCo models through ``MjSpec`` (:func:`~anima.design.build.build_model`,
  :func:`~anima.design.build.design_xml`) and the worlds (flat, gaps, fluid);
- ``envs``: the three-stage :class:`~anima.design.envs.DesignEnv` and the registry (``locomotion-2d``,
  ``locomotion-3d``, ``swimmer``, ``gap-crosser``) with each env's initial design, reward and termination;
- ``policy``: the GNN + joint-specialised-MLP actor-critic (``anima.rl.gnn`` for the graph layers);
- ``config`` / ``train``: :class:`~anima.design.config.DesignConfig` and ``train_design`` (Transform2Act,
  the no-GNN ablation, random graph search) on the shared PPO of ``anima.rl``;
- ``runs``: loading runs or shipped designs (``assets/pretrained/design/<env>.pt``); ``viz``: videos,
  pictures, learning curves; ``commands``: ``anima design train | evaluate | render | export``.
"""
