"""Robot and microphone adapters, the EP scheduler and the capture session."""
