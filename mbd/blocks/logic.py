"""Logic blocks."""
__all__: list[str] = []
