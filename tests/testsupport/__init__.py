"""Helpers shared by the pytest suites and the rostest nodes (import as ``testsupport.X``)."""
