"""skytwin.agents."""
