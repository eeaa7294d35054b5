"""The Gymnasium shells around the model: the road of an env (`.course`), the single and
vector envs, their arguments in JSON form and the rendering (the ``render`` extra)."""
