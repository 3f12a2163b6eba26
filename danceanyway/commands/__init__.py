"""The ``danceanyway`` subcommands, one module each; what they share is in :mod:`.shared`."""
