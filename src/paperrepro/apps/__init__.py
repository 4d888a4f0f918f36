"""apps: the command lines (``paperrepro run|walk|campaign``), the top floor of the package."""
