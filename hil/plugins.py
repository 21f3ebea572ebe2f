"""Plugins named by import path or installed under an entry point (placeholder, issue 27)."""
