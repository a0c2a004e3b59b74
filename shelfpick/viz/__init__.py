"""Pictures people look at instead of numbers: top views, histograms, benchmark plots."""
