"""bags: reading and decoding robot recordings into records."""
