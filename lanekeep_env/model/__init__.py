"""The filters' model, as pure functions of ``(state, params)``: the lagged car's dynamics (3),
the lane and its barriers, the closed-form and sampled filters, their design, curved roads."""
