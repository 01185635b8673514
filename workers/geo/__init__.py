"""The Earth and its data: geographic frames (lon/lat to planning metres and back), NetCDF
current datasets (reading, validating, slicing) and their stores."""
