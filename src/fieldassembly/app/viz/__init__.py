"""Figures and animations (matplotlib is imported only in this subpackage)."""
