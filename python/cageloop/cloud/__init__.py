"""Point-cloud processing: normals, orientation, stray points, the table, the fit's constraints."""
