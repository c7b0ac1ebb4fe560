"""What many simulations answer: the DLCC search, gain trade-off, executors, measured-data
comparison."""
