"""Vehicle agents: one asyncio process per AUV/ASV (the fleet runtime)."""
