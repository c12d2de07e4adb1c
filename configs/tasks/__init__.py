"""Shipped peg-in-hole tasks."""
