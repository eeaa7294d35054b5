"""Integrations with tools that live in their own environments (not installed with the project)."""
