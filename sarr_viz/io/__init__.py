"""File formats: BOP results CSV, models_info.json, BOP dataset layout, atomic writes."""

from .atomic import atomic_path, atomic_write_bytes, atomic_write_text

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text"]
