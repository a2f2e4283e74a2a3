mod smoke { #[test] fn loads() {} }
