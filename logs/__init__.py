"""MCAP recording of every episode, the tolerant reader, episodes -> training arrays and datasets, LeRobot export."""
