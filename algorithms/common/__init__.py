"""Building blocks shared by the algorithms: networks, replay, learning cores."""
