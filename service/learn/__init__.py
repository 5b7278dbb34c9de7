"""Building models: fitting, the I-POMDP simulator, policy gradient, evaluation."""
