"""``hoverfuse evaluate``: the paper's metrics (Section 5), reports, and the PNGs of Figs. 4-9."""
