"""The inverse problem: size an extended outer-race defect from a recording."""
