"""Physics-based motion imitation with residual force control (thesis ch. 2): train, evaluate, render, plot."""
