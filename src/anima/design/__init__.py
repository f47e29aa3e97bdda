"""Transform2Act (thesis ch. 3): one policy that designs a body (skeleton, then attributes) and controls it.

Modules, each readable on its own:

- ``graph``: :class:`~anima.design.graph.Design` (a tree of joints with bounded attributes), the skeleton
  and attribute edits, random designs, JSON save/load;
- ``build``: designs to MuJoCo models through ``MjSpec`` (:func:`~anima.design.build.build_model`,
  :func:`~anima.design.build.design_xml`), the worlds (flat, gaps, fluid), and the body alone for attaching
  into other models (:func:`~anima.design.build.body_spec`);
- ``envs``: the three-stage :class:`~anima.design.envs.DesignEnv` and the registry (``locomotion-2d``,
  ``locomotion-3d``, ``swimmer``, ``gap-crosser``, or a custom ``module:function``) with each env's initial
  design, reward, termination and terrain; :class:`~anima.design.envs.BodyProbe` reads a body's state;
- ``policy``: the GNN + joint-specialised-MLP actor-critic (``anima.rl.gnn`` for the graph layers and the
  grouped matmuls) and :class:`~anima.design.policy.ExecutionPolicy`, the controller exported with a body;
- ``config`` / ``train``: :class:`~anima.design.config.DesignConfig` and ``train_design`` (Transform2Act,
  the no-GNN ablation, random graph search) on the shared PPO of ``anima.rl``;
- ``runs``: loading runs or shipped designs (``assets/pretrained/design/<method>/<env>.pt``); ``viz``:
  videos, pictures, learning curves; ``commands``: ``anima design train | evaluate | render | export | ship``.
"""
