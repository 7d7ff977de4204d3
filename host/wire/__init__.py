"""The wire protocol: COBS framing, CRC-16 and the message codec (autogen/ is generated)."""
