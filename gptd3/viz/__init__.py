"""What people look at: the colour palette, the Rerun recordings and the matplotlib figures."""
