# The whole Razor architecture: every feature on (the defaults of razor/core/config.h).
razor_add_variant(NAME full)
