"""The independent reference of eqs. 11/12, its sampled-data loop (CasADi's VM and compiled) and its round-off spread."""
