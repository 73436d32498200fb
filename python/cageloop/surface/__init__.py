"""The object's surface: its oriented samples (stage 1) and the RBF offset surface S_r (stage 2)."""
