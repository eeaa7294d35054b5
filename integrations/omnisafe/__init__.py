"""OmniSafe on LaneKeepLag: the CMDP adapter, the safety-gymnasium patch, training and export."""
