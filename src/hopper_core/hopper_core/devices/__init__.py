"""Wire-level emulators of the hardware (servo bus, board) and their pseudo-terminal server."""
