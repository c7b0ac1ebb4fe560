"""Robot descriptions: TOML (DH) and URDF robot files, validation, payloads."""
