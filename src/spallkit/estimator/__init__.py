"""The inverse problem: size an extended outer- or inner-race defect from a recording."""
