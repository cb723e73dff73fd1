"""Parameter assessment (thesis chapter 5): sampler, renderer driver, comparator, interface data."""
