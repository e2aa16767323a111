"""Lookup-table blocks."""
__all__: list[str] = []
