"""AgentFormer: multi-agent stochastic trajectory forecasting on ETH/UCY (thesis ch. 10)."""
