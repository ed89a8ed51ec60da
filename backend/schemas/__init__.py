"""Request and response bodies, named by role (Create / Update / Public), one module per
router of backend/api/routes (shared bodies: base, errors)."""
