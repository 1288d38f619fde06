"""Recording, playback, offline replay and reports of skin sessions as MCAP bags (next phase)."""
