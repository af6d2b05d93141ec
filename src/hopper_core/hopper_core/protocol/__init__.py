"""Wire protocols: CDS5500 (Dynamixel protocol 1.0) and hopper-link (the board)."""
