"""Validators of this layer's config groups (registered with ahc.config.register_validator)."""
