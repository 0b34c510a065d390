"""Shared pytest configuration; area fixtures live beside their tests."""
