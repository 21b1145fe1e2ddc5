# Budget profile of the cross-modal matcher (fusion_nodes/seafuse_fusion/matcher/profiles/budget.yaml: every cost
# knob of the dense search turned down). Layer it over matcher.yaml:
#   params_files: [matcher.yaml, matcher_budget.yaml]
# Measured against the default: docs/matcher.md, "Results".
cross_modal_matcher:
  ros__parameters:
    profile: budget
