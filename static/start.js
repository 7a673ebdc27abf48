// Starts the dashboard once every script of the page has loaded.
"use strict";

startDashboard();
