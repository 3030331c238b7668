"""Figures: maps, scene graphs, training curves, curriculum outcomes and the leaderboard's boards."""
