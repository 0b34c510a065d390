"""ThinkBot client: the wire contract and HTTP clients. Imports no torch, fastapi or sim."""
