"""Host-side hardware drivers (pure core: clock and sleep injected, transports passed in)."""
