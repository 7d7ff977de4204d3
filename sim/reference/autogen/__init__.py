"""GENERATED from firmware/proto/schema.toml by tools/gen_protocol.py: never edit by hand."""
