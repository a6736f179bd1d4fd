"""The arm controller: one process, one real-time loop (read -> update -> write) for the arm."""
