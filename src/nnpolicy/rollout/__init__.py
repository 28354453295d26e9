"""Rolling out episodes: environment makers, batched simulators and the episode loop."""
