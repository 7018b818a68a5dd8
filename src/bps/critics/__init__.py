"""Q-function critics: batched ensemble, replay, TD training, advantage mean, validation."""
