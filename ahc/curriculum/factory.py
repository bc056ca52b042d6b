"""Placeholder validator hook, replaced by the curriculum layer."""
