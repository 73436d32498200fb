"""What comes in and goes out: mesh and point-cloud files, the bundled shapes, atomic file writing."""
