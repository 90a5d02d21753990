"""What people look at: paper-style plots of Results (:mod:`.plots`) and 3-D playback in meshcat
(:mod:`.playback`). Both only read Results; matplotlib and meshcat load when these are imported."""
