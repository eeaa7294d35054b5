"""What drives the car: the nominal controller (4), the scripted and adversarial commands, and
one episode of any policy with ``predict`` (`.rollout`)."""
