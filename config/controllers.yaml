# The controller node (Section 2.2) and the parameters of the eight controllers (Eq. 1-5, Fig. 5).
controllers:
  rate: 100 Hz
  stale_after: 0.25 s
  default: P+HC
  params: {}
