"""Skills: the Skill interface, scripted experts, learned ResNet18 + LSTM policies, their
training (DAgger, recurrent PPO), evaluation and the option executor."""
