"""Base modules every layer may use: errors, progress, loop topology."""
