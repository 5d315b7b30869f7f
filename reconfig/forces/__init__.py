"""Contact forces shared by every world: QP backends, the contact-force QP, the exact-cone
QP, force closure."""
